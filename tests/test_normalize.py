import jax.numpy as jnp
import numpy as np

from ppn_jax import normalize


def test_running_stats_match_numpy_over_several_updates():
    rng = np.random.default_rng(1)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)).astype(np.float32) for n in (50, 7, 200)]
    stats = normalize.init_stats((4,))
    for b in batches:
        stats = normalize.update_stats(stats, jnp.asarray(b))
    data = np.concatenate(batches)
    np.testing.assert_allclose(np.asarray(stats.mean), data.mean(0), rtol=1e-4)
    np.testing.assert_allclose(np.asarray(stats.var), data.var(0), rtol=1e-4)


def test_normalize_and_scale_clip():
    stats = normalize.RunningStats(mean=jnp.array([1.0]), var=jnp.array([4.0]), count=jnp.array(10.0))
    np.testing.assert_allclose(np.asarray(normalize.normalize(stats, jnp.array([[5.0], [101.0]]), 10.0)),
                               [[2.0], [10.0]], rtol=1e-6)
    scalar = normalize.RunningStats(mean=jnp.array(5.0), var=jnp.array(4.0), count=jnp.array(10.0))
    np.testing.assert_allclose(np.asarray(normalize.scale(scalar, jnp.array([4.0, -50.0]), 10.0)), [2.0, -10.0],
                               rtol=1e-6)
