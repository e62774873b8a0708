<?xml version="1.0" encoding="UTF-8" ?>
<!--
  FastDDS participant profile for quick discovery between the processes of one machine.
  With the defaults, the first service call between two fresh processes waits 2-3 s for
  participant discovery; announcing every 250 ms cuts that to well under a second.
  Load it with FASTRTPS_DEFAULT_PROFILES_FILE=<this file> (the tests and `prfi demo` do).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="prfi_fast_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>10</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
            <initialAnnouncements>
              <count>10</count>
              <period>
                <sec>0</sec>
                <nanosec>50000000</nanosec>
              </period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
