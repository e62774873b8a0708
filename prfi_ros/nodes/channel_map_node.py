"""channel_map_node: publishes the channel map of a scene and radio profile, latched.

Topics (all latched: KeepLast(1), RELIABLE, TRANSIENT_LOCAL):

* ``channel_map`` (prfi_interfaces/ChannelMap): voxel absorption field, obstacle and no-fly
  flags, flight grid and link budget; ``revision`` grows with every change. A scene with
  polygon prisms (e.g. ``helsinki``) is published exactly, as its solids, without voxels.
* ``capacity_map`` (sensor_msgs/PointCloud2): fields x, y, z (m) and capacity (bit/s) from
  the ``capacity_source`` point to every flight-grid point, on ``capacity_channel``. It is
  computed by a worker thread (seconds on a district such as Helsinki), so the services
  answer meanwhile; it follows the channel map it belongs to.
* ``scene_markers`` (visualization_msgs/MarkerArray): obstacles, absorbers, no-fly zones
  (a CUBE per box, a TRIANGLE_LIST of the extruded footprint per polygon prism).

Services: ``load_scene`` (prfi_interfaces/LoadScene) loads another scene and/or radio
profile; ``set_absorption`` (prfi_interfaces/SetAbsorption) changes the absorption of a box
of voxels (e.g. a collapsed building; on an exact map, of the whole solids inside the box).
Both republish. Setting the ``scene_file``, ``radio_profile`` or ``voxel_size_m`` parameter
at run time reloads the same way; a value that does not load is rejected with the reason.
Without parameters the node serves the bundled paper city (``scene_file`` defaults to
``paper_city``) and says so in its log; an empty or invalid ``scene_file`` at start-up ends
the node with exit code 2 and a message naming the key.
"""

from __future__ import annotations

import sys
import threading
from typing import Any

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from prfi_interfaces.msg import ChannelMap
from prfi_interfaces.srv import LoadScene, SetAbsorption
from prfi_ros.nodes.map_codec import channel_map_message, point_array
from prfi_ros.nodes.map_model import DEFAULT_MAX_VOXELS, ChannelMapModel
from prfi_ros.nodes.parameters import (
    ParamSpec,
    current_values,
    declare,
    parameter_validator,
)
from prfi_ros.nodes.plan_messages import subnormal_field
from prfi_ros.nodes.qos import LATCHED_QOS
from prfi_ros.nodes.spin import run_node
from prfi_ros.nodes.visualization import capacity_cloud, capacity_points, scene_markers
from prfi_ros.planning.channels import CHANNEL_NAMES, make_channel
from prfi_ros.planning.errors import ConfigError, InvalidArgumentError, PrfiError
from prfi_ros.planning.grid import check_grid_memory

#: The scene served when no ``scene_file`` is given: the paper's city, bundled.
DEFAULT_SCENE = "paper_city"

#: Parameters that define the map: changing one reloads the scene.
MAP_KEYS = ("scene_file", "radio_profile", "voxel_size_m", "max_voxels")

PARAMETERS = (
    ParamSpec(
        "scene_file",
        DEFAULT_SCENE,
        f"scene YAML path or bundled scene name (default {DEFAULT_SCENE}, the paper city)",
    ),
    ParamSpec("radio_profile", "paper", "radio profile YAML path or bundled profile name"),
    ParamSpec(
        "voxel_size_m",
        0.0,
        "voxel edge, m; 0: the largest size that keeps every box face on a voxel boundary",
        value_range=(0.0, 1000.0),
    ),
    ParamSpec(
        "max_voxels",
        DEFAULT_MAX_VOXELS,
        "largest number of voxels a published map may have",
        value_range=(1, 50_000_000),
    ),
    ParamSpec("frame_id", "", "frame of the published map; empty: the scene's frame"),
    ParamSpec(
        "capacity_source",
        [5.0, 5.0, 0.0],
        "point (x, y, z in m) the capacity_map is computed from, e.g. the BS",
        value_range=(-1e7, 1e7),
        length=3,
    ),
    ParamSpec(
        "capacity_channel",
        "tomographic",
        "channel model of the capacity_map",
        choices=CHANNEL_NAMES,
    ),
)


#: Float fields of a SetAbsorption request, by name.
SET_ABSORPTION_FLOAT_FIELDS = (
    *(f"region.{corner}.{axis}" for corner in ("min", "max") for axis in "xyz"),
    "absorption_db_per_m",
)


class _Rejected(Exception):
    """A load_scene request the parameter check rejected; the text is the reason."""


class ChannelMapNode(Node):
    """Serve a scene's channel map, capacity cloud and markers; accept live updates."""

    def __init__(self) -> None:
        super().__init__("channel_map_node")
        values = declare(self, PARAMETERS)
        self.model = ChannelMapModel.load(
            values["scene_file"],
            values["radio_profile"],
            values["voxel_size_m"],
            values["max_voxels"],
        )
        self.revision = 0
        self._pending: tuple[tuple[Any, ...], ChannelMapModel] | None = None
        # the capacity cloud is computed by one worker thread, latest request first
        self._cloud_wake = threading.Condition()
        self._cloud_request: tuple[int, Any, Any, np.ndarray, Header] | None = None
        self._cloud_serial = 0
        self._cloud_worker = threading.Thread(
            target=self._cloud_loop, name="capacity_cloud", daemon=True
        )
        self._cloud_worker.start()
        self.map_pub = self.create_publisher(ChannelMap, "channel_map", LATCHED_QOS)
        self.cloud_pub = self.create_publisher(PointCloud2, "capacity_map", LATCHED_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, "scene_markers", LATCHED_QOS)
        self.add_on_set_parameters_callback(
            parameter_validator(
                PARAMETERS, lambda: current_values(self, PARAMETERS), self._check_update
            )
        )
        self.add_post_set_parameters_callback(self._apply_update)
        self.create_service(LoadScene, "load_scene", self._on_load_scene)
        self.create_service(SetAbsorption, "set_absorption", self._on_set_absorption)
        self._log_model()
        self.publish_all()

    # ------------------------------------------------------------------ publishing
    @property
    def frame_id(self) -> str:
        """The frame of everything published: the parameter, or the scene's frame."""
        return str(self.get_parameter("frame_id").value) or self.model.base_scene.frame

    def _header(self) -> Header:
        return Header(frame_id=self.frame_id, stamp=self.get_clock().now().to_msg())

    def publish_map(self) -> None:
        """Publish the channel map (new revision) and the scene markers."""
        self.revision += 1
        header = self._header()
        self.map_pub.publish(
            channel_map_message(self.model, self.revision, header.frame_id, header.stamp)
        )
        self.marker_pub.publish(scene_markers(self.model.scene, header))
        self.get_logger().info(
            f"published channel_map revision {self.revision}: {self.model.base_scene.name}, "
            f"{self._geometry()}, radio {self.model.radio.name}"
        )

    def _geometry(self) -> str:
        """How the published map holds the scene's solids (for the log)."""
        if self.model.voxels is None:
            scene = self.model.scene
            n = len(scene.obstacles) + len(scene.absorbers) + len(scene.no_fly_zones)
            return f"exact: {n} solids (polygon prisms and boxes, no voxels)"
        return f"{self.model.voxels.dims} voxels of {self.model.voxel_size} m"

    def publish_capacity(self) -> None:
        """Publish the capacity cloud from ``capacity_source`` on ``capacity_channel``.

        Computed in the background (a district's grid takes seconds) while the node keeps
        serving; a newer request replaces one not yet started, and a cloud whose request
        was superseded while it was computed is not published.
        """
        source = np.asarray(self.get_parameter("capacity_source").value, dtype=float)
        channel = make_channel(
            str(self.get_parameter("capacity_channel").value), self.model.scene, self.model.radio
        )
        with self._cloud_wake:
            self._cloud_serial += 1
            self._cloud_request = (
                self._cloud_serial,
                self.model.scene,
                channel,
                source,
                self._header(),
            )
            self._cloud_wake.notify()

    def _cloud_loop(self) -> None:
        """The worker: compute each requested cloud and publish it unless superseded."""
        while True:
            with self._cloud_wake:
                while self._cloud_request is None:
                    self._cloud_wake.wait()
                serial, scene, channel, source, header = self._cloud_request
                self._cloud_request = None
            try:
                points, capacity = capacity_points(scene, channel, source)
                msg = capacity_cloud(points, capacity, header)
            except Exception as exc:  # the node must survive a failed cloud
                self.get_logger().error(f"capacity_map not computed: {exc!r}")
                continue
            with self._cloud_wake:
                if serial != self._cloud_serial:
                    continue  # a newer request is waiting or computing
                try:
                    self.cloud_pub.publish(msg)
                except Exception:  # shutting down: the context is gone
                    return
            self.get_logger().debug(f"published capacity_map: {points.shape[0]} points")

    def publish_all(self) -> None:
        """Publish map, markers and capacity cloud."""
        self.publish_map()
        self.publish_capacity()

    def _log_model(self) -> None:
        scene = self.model.base_scene
        given = str(self.get_parameter("scene_file").value)
        default = ""
        if given == DEFAULT_SCENE:
            default = " (the bundled default; set scene_file to change it)"
        origin = (
            f", origin {scene.origin.lat_deg:.6f}, {scene.origin.lon_deg:.6f}, "
            f"{scene.origin.alt_m:g} m"
            if scene.origin is not None
            else ""
        )
        self.get_logger().info(
            f"scene {scene.name} from {scene.source or given}{default}: "
            f"{len(scene.obstacles)} buildings, region {scene.region_lo}..{scene.region_hi} m"
            f"{origin}; radio {self.model.radio.name}"
        )
        if self.model.misaligned_faces:
            self.get_logger().warning(
                f"{self.model.misaligned_faces} box faces are not on voxel boundaries at "
                f"{self.model.voxel_size} m: the map approximates the scene (set "
                "voxel_size_m to 0 for an exact map)"
            )

    # ------------------------------------------------------------------ parameters
    def _map_key(self) -> tuple[Any, ...]:
        """The present values of the MAP_KEYS parameters."""
        return tuple(self.get_parameter(k).value for k in MAP_KEYS)

    def _check_update(self, proposed: dict[str, Any]) -> str | None:
        """Cross check of a parameter update: a new map must load (reason if not)."""
        self._pending = None
        key = tuple(proposed[k] for k in MAP_KEYS)
        if key == self._map_key():
            return None
        try:
            model = ChannelMapModel.load(*key)
            check_grid_memory(model.scene)  # the flight grid must fit before it is published
        except PrfiError as err:
            return str(err)
        self._pending = (key, model)
        return None

    def _apply_update(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        if self._pending is not None:
            key, model = self._pending
            self._pending = None
            if key == self._map_key():
                self.model = model
                self._log_model()
                self.publish_all()
                return
        if "frame_id" in names:
            self.publish_all()
        elif names & {"capacity_source", "capacity_channel"}:
            self.publish_capacity()

    # ------------------------------------------------------------------ services
    def _on_load_scene(
        self, request: LoadScene.Request, response: LoadScene.Response
    ) -> LoadScene.Response:
        params = []
        if request.scene_file:
            params.append(Parameter("scene_file", value=request.scene_file))
        if request.radio_profile:
            params.append(Parameter("radio_profile", value=request.radio_profile))
        try:
            if not params:
                raise ConfigError("scene_file", "give a scene_file and/or a radio_profile")
            result = self.set_parameters_atomically(params)
            if not result.successful:
                # The reason names the key already ("INVALID_CONFIG (scene_file): ...").
                reason = result.reason
                if not any(p.name in reason for p in params):
                    reason = str(ConfigError(params[0].name, reason))
                raise _Rejected(reason)
        except (ConfigError, _Rejected) as err:
            response.error_code = LoadScene.Response.INVALID_CONFIG
            response.error_msg = str(err)
            self.get_logger().warning(f"load_scene rejected: {err}")
        except Exception as exc:  # the node must survive any request
            response.error_code = LoadScene.Response.INVALID_CONFIG
            response.error_msg = f"unexpected error: {exc!r}"
            self.get_logger().error(f"load_scene failed: {exc!r}")
        else:
            response.error_code = LoadScene.Response.SUCCESS
            response.error_msg = f"loaded {self.model.base_scene.name} ({self.model.radio.name})"
        response.revision = self.revision
        return response

    def _on_set_absorption(
        self, request: SetAbsorption.Request, response: SetAbsorption.Response
    ) -> SetAbsorption.Response:
        try:
            bad = subnormal_field(request, SET_ABSORPTION_FLOAT_FIELDS)
            if bad is not None:
                raise InvalidArgumentError(
                    bad[0],
                    f"{bad[1]!r} is not a usable number: was a Python int put in this float64 "
                    "field? rclpy serialises ints there wrongly; send a float (e.g. 10.0)",
                )
            changed = self.model.set_absorption(
                point_array(request.region.min),
                point_array(request.region.max),
                request.absorption_db_per_m,
                bool(request.obstacle),
            )
        except PrfiError as err:
            response.error_code = SetAbsorption.Response.INVALID_ARGUMENT
            response.error_msg = str(err)
            self.get_logger().warning(f"set_absorption rejected: {err}")
        except Exception as exc:  # the node must survive any request
            response.error_code = SetAbsorption.Response.INVALID_ARGUMENT
            response.error_msg = f"unexpected error: {exc!r}"
            self.get_logger().error(f"set_absorption failed: {exc!r}")
        else:
            response.error_code = SetAbsorption.Response.SUCCESS
            response.voxels_changed = changed
            if changed:
                self.publish_all()
            response.error_msg = f"{changed} voxels changed"
        response.revision = self.revision
        return response


def main(args: list[str] | None = None) -> int:
    """Run channel_map_node until shut down; 2 if the start-up parameters are invalid."""
    return run_node("channel_map_node", ChannelMapNode, lambda _: SingleThreadedExecutor(), args)


if __name__ == "__main__":
    sys.exit(main())
