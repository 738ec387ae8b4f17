"""Plain NumPy (float64) versions of the PPN network and loss, written with loops from the formulas in docs/ppn.md,
to hold the JAX code to them."""

import math

import numpy as np


def _dense(p, x):
    return x @ np.asarray(p["kernel"], np.float64) + np.asarray(p["bias"], np.float64)


def _unit(z):
    return z / max(np.linalg.norm(z), 1e-6)


def encode(P, x):
    z = np.tanh(_dense(P["encoder_layers_0"], x))
    return _unit(np.tanh(_dense(P["encoder_layers_1"], z)))


def transition(P, s, a):
    z = s
    for name in ("transition_layers_0", "transition_layers_1"):
        z = z + np.tanh(_dense(P[name], np.concatenate([z, a])))
    return _unit(z)


def mean(P, s):
    return _dense(P["policy_head"], s)


def value(P, s):
    return _dense(P["value_head"], s)[0]


def reward(P, s, a):
    return _dense(P["reward_head"], np.concatenate([s, a]))[0]


def log_prob(a, mu, log_std):
    return sum(-0.5 * ((a[j] - mu[j]) / math.exp(log_std[j])) ** 2 - log_std[j] - 0.5 * math.log(2 * math.pi)
               for j in range(len(a)))


def huber(e):
    return 0.5 * e * e if abs(e) <= 1 else abs(e) - 0.5


def squared(e):
    return 0.5 * e * e


def head(terms, real_state_full):
    """A head's per-sample loss from its valid terms [(depth, term)]: their mean, or the depth-0 term plus the mean
    of the deeper ones."""
    if not terms:
        return 0.0
    if not real_state_full:
        return sum(t for _, t in terms) / len(terms)
    deeper = [t for i, t in terms if i > 0]
    return sum(t for i, t in terms if i == 0) + (sum(deeper) / len(deeper) if deeper else 0.0)


def ppn_loss(P, batch, log_std, d_pi, d_v, d_r, eps, eps_v, eps_r, alpha_v, alpha_r, alpha_h, h, clip_heads=True,
             real_state_full=False):
    """The minibatch loss and its per-sample terms, one sample and one depth at a time."""
    b = {k: np.asarray(v, np.float64) for k, v in batch._asdict().items()}
    log_std = np.broadcast_to(np.asarray(log_std, np.float64), b["actions"].shape[-1:])
    entropy = sum(ls + 0.5 * (math.log(2 * math.pi) + 1) for ls in log_std)
    total = 0.0
    B, S = b["mask"].shape
    for n in range(B):
        states = [encode(P, b["obs"][n])]
        for i in range(S - 1):
            states.append(transition(P, states[-1], b["actions"][n, i]))
        terms = []
        for i in range(d_pi):
            if b["mask"][n, i]:
                logp = log_prob(b["actions"][n, i], mean(P, states[i]), log_std)
                ratio = math.exp(logp - b["logp_old"][n, i])
                ref = b["ref_logp"][n, i]
                ratio_clip = min(max(math.exp(logp - ref), 1 - eps), 1 + eps) * math.exp(ref - b["logp_old"][n, i])
                adv = b["advantages"][n, i]
                terms.append((i, max(-ratio * adv, -ratio_clip * adv)))
        loss = head(terms, real_state_full) - alpha_h * entropy
        terms = []
        for i in range(d_v + 1):
            if b["mask"][n, i]:
                v, ref, target = value(P, states[i]), b["ref_value"][n, i], b["returns"][n, i]
                v_clip = ref + min(max(v - ref, -eps_v), eps_v)
                terms.append((i, max(h(v - target), h(v_clip - target)) if clip_heads else h(v - target)))
        loss += alpha_v * head(terms, real_state_full)
        terms = []
        for i in range(d_r):
            if b["mask"][n, i]:
                r = reward(P, states[i], b["actions"][n, i])
                ref, target = b["ref_reward"][n, i], b["rewards"][n, i]
                r_clip = ref + min(max(r - ref, -eps_r), eps_r)
                terms.append((i, max(h(r - target), h(r_clip - target)) if clip_heads else h(r - target)))
        loss += alpha_r * head(terms, real_state_full)
        total += loss
    return total / B
