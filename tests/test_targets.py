"""GAE, windows and validity masks against plain Python loops."""

import jax.numpy as jnp
import numpy as np

from ppn_jax import targets


def gae_reference(rewards, values, next_values, terminated, truncated, gamma, lam):
    """A plain loop over one env's segment, straight from the definition."""
    n = len(rewards)
    advantages = np.zeros(n)
    after = 0.0
    for t in reversed(range(n)):
        bootstrap = 0.0 if terminated[t] else next_values[t]
        delta = rewards[t] + gamma * bootstrap - values[t]
        ended = terminated[t] or truncated[t]
        after = delta + (0.0 if ended else gamma * lam * after)
        advantages[t] = after
    return advantages


def test_gae_matches_loop_with_terminations_and_truncations():
    rng = np.random.default_rng(0)
    T, E = 12, 3
    rewards = rng.normal(size=(T, E)).astype(np.float32)
    values = rng.normal(size=(T, E)).astype(np.float32)
    next_values = rng.normal(size=(T, E)).astype(np.float32)
    terminated = np.zeros((T, E), bool)
    truncated = np.zeros((T, E), bool)
    terminated[3, 0] = terminated[8, 1] = True
    truncated[5, 0] = truncated[2, 2] = truncated[11, 1] = True
    got = targets.gae(*map(jnp.asarray, (rewards, values, next_values, terminated, truncated)), 0.99, 0.95)
    for e in range(E):
        want = gae_reference(rewards[:, e], values[:, e], next_values[:, e], terminated[:, e], truncated[:, e],
                             0.99, 0.95)
        np.testing.assert_allclose(np.asarray(got[:, e]), want, rtol=1e-5, atol=1e-5)


def test_truncation_bootstraps_and_termination_does_not():
    # One step each: reward 1, value of the next (true) observation 10.
    ones = jnp.ones((1, 2))
    got = targets.gae(ones, jnp.zeros((1, 2)), 10 * ones, jnp.array([[True, False]]), jnp.array([[False, True]]),
                      0.5, 1.0)
    np.testing.assert_allclose(np.asarray(got), [[1.0, 1.0 + 0.5 * 10]])


def mask_reference(ended, num_states):
    T = len(ended)
    mask = np.zeros((T, num_states))
    for t in range(T):
        for i in range(num_states):
            mask[t, i] = float(t + i < T and not any(ended[t:t + i]))
    return mask


def test_mask_counts_exactly_the_terms_in_the_same_episode_and_segment():
    # Segment of 8 steps: a termination after step 2, a truncation after step 5, samples near the end.
    ended = np.zeros((8, 1), bool)
    ended[2, 0] = True  # termination
    ended[5, 0] = True  # truncation
    mask = np.asarray(targets.validity_mask(jnp.asarray(ended), 3))[:, :, 0]
    np.testing.assert_array_equal(mask, mask_reference(ended[:, 0], 3))
    # Spelled out: a sample may look ahead only within its episode and the segment.
    np.testing.assert_array_equal(mask, [
        [1, 1, 1],  # t=0: x_1, x_2 in the same episode
        [1, 1, 0],  # t=1: x_3 follows the termination after step 2
        [1, 0, 0],  # t=2: ends here
        [1, 1, 1],
        [1, 1, 0],  # t=4: x_6 follows the truncation after step 5
        [1, 0, 0],  # t=5
        [1, 1, 0],  # t=6: x_8 is past the segment
        [1, 0, 0],  # t=7
    ])


def test_windows_gather_future_steps_in_sample_major_order():
    T, E, S = 5, 2, 3
    x = jnp.arange(T * E).reshape(T, E)  # value 2t + e
    w = np.asarray(targets.windows(x, S))
    assert w.shape == (T * E, S)
    for t in range(T):
        for e in range(E):
            want = [2 * min(t + i, T - 1) + e for i in range(S)]
            np.testing.assert_array_equal(w[t * E + e], want)
    masks = np.asarray(targets.mask_windows(jnp.zeros((T, E), bool), S))
    assert masks.shape == (T * E, S)
    np.testing.assert_array_equal(masks[(T - 1) * E], [1, 0, 0])
