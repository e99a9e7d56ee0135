import numpy as np
import pytest

from hoi_agents.adversarial.demo import ArrayDemoSource, DemoSource
from hoi_agents.adversarial.replay import DiscObsCollector, TransitionReplay


def test_fifo_replay_order_capacity_and_sampling(rng):
    buf = TransitionReplay(capacity=5, dim=2)
    buf.add(np.arange(6).reshape(3, 2))
    assert len(buf) == 3
    buf.add(np.arange(6, 14).reshape(4, 2))
    assert len(buf) == 5
    np.testing.assert_array_equal(buf.oldest_first()[:, 0], [4, 6, 8, 10, 12])
    s = buf.sample(1000, rng)
    assert s.shape == (1000, 2) and set(s[:, 0]) == {4, 6, 8, 10, 12}
    with pytest.raises(ValueError, match="empty"):
        TransitionReplay(3, 2).sample(1, rng)


def _info(v):
    return {"disc_obs": np.array([v, -v], np.float32)}


def test_collector_pairs_never_span_episodes():
    col = DiscObsCollector(n_envs=2, history_len=1)
    col.start([_info(0), _info(100)])
    col.begin_rollout(3)
    # env 0: 0 -> 1 -> 2(done, reset to 50) -> 51 ; env 1: 100 -> 101 -> 102 -> 103
    col.record(0, [_info(1), _info(101)], np.array([False, False]), [{}, {}])
    col.record(1, [_info(2), _info(102)], np.array([True, False]), [_info(50), {}])
    col.record(2, [_info(51), _info(103)], np.array([False, False]), [{}, {}])
    pairs = col.transitions[..., ::2]  # first feature of each frame
    np.testing.assert_array_equal(pairs[:, 0], [[0, 1], [1, 2], [50, 51]])
    np.testing.assert_array_equal(pairs[:, 1], [[100, 101], [101, 102], [102, 103]])


def test_collector_history_padding_and_order():
    col = DiscObsCollector(n_envs=1, history_len=2)
    col.start([_info(0)])
    col.begin_rollout(3)
    col.record(0, [_info(1)], np.array([False]), [{}])
    col.record(1, [_info(2)], np.array([True]), [_info(9)])
    col.record(2, [_info(10)], np.array([False]), [{}])
    firsts = col.transitions[:, 0, ::2]
    np.testing.assert_array_equal(firsts, [[0, 0, 1], [0, 1, 2], [9, 9, 10]])
    assert col.transition_dim == 6


def test_collector_missing_key_error():
    col = DiscObsCollector(n_envs=1)
    with pytest.raises(KeyError, match=r"disc_obs.*reset"):
        col.start([{"other": 1}])


def test_array_demo_source(rng):
    x = np.arange(8, dtype=np.float32).reshape(4, 2)
    src = ArrayDemoSource(x, weights=np.array([0, 0, 1, 0]))
    assert isinstance(src, DemoSource)
    np.testing.assert_array_equal(src.sample(5, rng), np.repeat(x[2:3], 5, axis=0))
    assert ArrayDemoSource(x).sample(7, rng).shape == (7, 2)
    with pytest.raises(ValueError, match="weights"):
        ArrayDemoSource(x, weights=np.array([1.0, -1.0, 0, 0]))
