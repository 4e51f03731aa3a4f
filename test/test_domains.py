"""A ROS_DOMAIN_ID of one's own (pos_common.domains): two test sessions, or a session and a
sweep, side by side never share one (ROS-free)."""

import subprocess
import sys

import pytest

from pos_common.domains import DOMAIN_IDS, claim_domain_id, session_domain_id



def test_if_two_sessions_claim_an_id_then_they_get_different_ones_until_one_releases(
        tmp_path):
    """Two claims in one process (each holds its own lock, as two sessions do) never get
    the same id, whatever the PID says; with every id held the third is refused in one
    line; an id released (the lock file closed, or the session ended) is claimed again."""
    first_id, first = claim_domain_id(tmp_path, ids=[41, 42])
    second_id, second = claim_domain_id(tmp_path, ids=[41, 42])
    assert {first_id, second_id} == {41, 42}
    with pytest.raises(RuntimeError, match=r'every ROS_DOMAIN_ID in \[41, 42\] is held'):
        claim_domain_id(tmp_path, ids=[41, 42])
    first.close()
    again_id, again = claim_domain_id(tmp_path, ids=[41, 42])
    assert again_id == first_id
    second.close()
    again.close()


def test_if_another_process_holds_an_id_then_this_session_takes_another(tmp_path):
    """Across processes (two pytest sessions): the other's claim is respected while it
    runs, and its id is free again once it has exited."""
    script = ('import sys; from pos_common.domains import claim_domain_id; '
              'from pathlib import Path; domain, lock = claim_domain_id('
              'Path(sys.argv[1]), ids=[7, 8]); print(domain, flush=True); sys.stdin.read()')
    other = subprocess.Popen([sys.executable, '-c', script, str(tmp_path)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        held = int(other.stdout.readline())
        mine, lock = claim_domain_id(tmp_path, ids=[7, 8])
        assert mine != held
        lock.close()
    finally:
        other.communicate('', timeout=30)
    free, lock = claim_domain_id(tmp_path, ids=[held])
    assert free == held
    lock.close()


def test_if_no_id_is_given_then_the_session_claims_one_and_a_given_one_is_kept(tmp_path):
    """What conftest does: without ROS_DOMAIN_ID it claims a free id (held: a claim of it is
    refused while the session lasts); an explicit ROS_DOMAIN_ID is used as given."""
    environ = {}
    lock = session_domain_id(environ, tmp_path)
    domain = int(environ['ROS_DOMAIN_ID'])
    assert domain in DOMAIN_IDS
    with pytest.raises(RuntimeError):
        claim_domain_id(tmp_path, ids=[domain])
    lock.close()
    given = {'ROS_DOMAIN_ID': '61'}
    assert session_domain_id(given, tmp_path) is None and given == {'ROS_DOMAIN_ID': '61'}
