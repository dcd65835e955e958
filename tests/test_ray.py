"""The same seam on a real (local, loopback-only) Ray: same rows, and a dying worker costs only
its trials, which Ray runs again."""

import pytest
from conftest import learn_small
from test_determinism import landings, rows

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    marker = tmp_path_factory.mktemp("crash") / "crashed-once"
    mp = pytest.MonkeyPatch()
    # A worker evaluating trial 100 (in the middle of an explore batch) dies, once.
    mp.setenv("ACROCUR_TEST_CRASH_ONCE", f"100:{marker}")
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
    yield marker
    ray.shutdown()
    mp.undo()


def test_ray_gives_the_rows_of_local_workers_even_when_a_worker_dies(
    local_ray, learned_run, tmp_path
):
    run = learn_small(tmp_path / "ray", backend="ray")
    assert local_ray.exists(), "the injected worker death did not happen"
    assert rows(run) == rows(learned_run)
    assert landings(run) == landings(learned_run)
    assert (run / "models" / "hop.json").read_text() == (
        learned_run / "models" / "hop.json"
    ).read_text()


def test_flip_trials_carry_their_hop_model_to_ray_workers_and_give_the_same_rows(
    local_ray, tmp_path
):
    """Hop then flip: the flip specs carry the frozen hop model to the Ray workers."""
    kw = dict(skills=["hop", "flip"], trials=160, seed=4)
    on_ray = learn_small(tmp_path / "ray", backend="ray", **kw)
    local = learn_small(tmp_path / "local", **kw)
    assert rows(on_ray) == rows(local)
    assert any(p.name == "skill=flip" for p in (on_ray / "experiences").iterdir())
    assert sorted(p.name for p in (on_ray / "contexts").iterdir()) == sorted(
        p.name for p in (local / "contexts").iterdir()
    )
