"""A free DDS domain for a node set of our own: inside 1..101, no participant on it, no
other prfi process holding it (real participants, no mocks)."""

from __future__ import annotations

from conftest import DOMAIN_ID
from ros_client import RosClient

from prfi_ros.nodes.domains import (
    MAX_RECOMMENDED_DOMAIN,
    candidate_domains,
    domain_in_use,
    pick_free_domain,
)


def _free_other_than(*taken: int) -> int:
    return next(d for d in candidate_domains() if d not in taken and not domain_in_use(d))


def test_a_domain_with_a_participant_is_in_use_and_skipped():
    client = RosClient("prfi_domain_probe")  # a real DDS participant on this run's domain
    try:
        assert domain_in_use(DOMAIN_ID)
        other = _free_other_than(DOMAIN_ID)
        with pick_free_domain([DOMAIN_ID, other]) as lease:
            assert lease.domain_id == other
    finally:
        client.close()


def test_a_leased_domain_is_not_leased_twice_until_released():
    first = _free_other_than(DOMAIN_ID)
    second = _free_other_than(DOMAIN_ID, first)
    lease = pick_free_domain([first, second])
    try:
        assert lease.domain_id == first
        with pick_free_domain([first, second]) as again:
            assert again.domain_id == second  # another prfi process holds `first`
    finally:
        lease.release()
    with pick_free_domain([first]) as back:
        assert back.domain_id == first


def test_candidates_are_the_recommended_range_without_the_default_domain():
    domains = candidate_domains(start=100)
    assert sorted(domains) == list(range(1, MAX_RECOMMENDED_DOMAIN + 1))
    assert domains[:3] == [100, 101, 1]
