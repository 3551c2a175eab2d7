"""Correct answers to notebook 04c's exercise, each written differently from the solution
(format: /work/exercise_spec.md point 1). Every one must pass every test of the exercise."""

ANSWER_FUNCTIONS = {
    "delayed_gate": ["ilcourse.algos.hg_dagger:SimulatedHuman.gate"],
}

RIGHT_ANSWERS = {
    "delayed_gate": {
        "the perceived risks shifted first (NaN before the delay), then a state machine":
            '''def delayed_gate(risks, threshold, release, delay):
    """human[t]: does the operator drive at step t, reacting to the risk of step t - delay (hysteresis)."""
    risks = np.asarray(risks, dtype=np.float64)
    perceived = np.full(len(risks), np.nan)          # NaN: nothing perceived yet
    perceived[delay:] = risks[:len(risks) - delay] if delay < len(risks) else []
    human, driving = [], False
    for p in perceived:
        if not np.isnan(p):
            driving = (p > threshold) if not driving else not (p <= release)
        human.append(driving)
    return np.array(human, dtype=bool)''',
        "a queue of what the operator has seen, as a person would remember it (returns a list)":
            '''def delayed_gate(risks, threshold, release, delay):
    """human[t]: does the operator drive at step t, reacting to the risk of step t - delay (hysteresis)."""
    from collections import deque
    seen = deque(maxlen=delay + 1)
    driving, human = False, []
    for r in risks:
        seen.append(r)
        if len(seen) > delay:            # the risk of step t - delay is now perceived
            r_then = seen[0]
            if driving and r_then <= release:
                driving = False
            elif not driving and r_then > threshold:
                driving = True
        human.append(bool(driving))
    return human''',
        "float32 risks and thresholds, index arithmetic":
            '''def delayed_gate(risks, threshold, release, delay):
    """human[t]: does the operator drive at step t, reacting to the risk of step t - delay (hysteresis)."""
    r = np.asarray(risks, dtype=np.float32)
    up, down = np.float32(threshold), np.float32(release)
    human = np.zeros(r.shape[0], dtype=np.bool_)
    for t in range(delay, r.shape[0]):
        previous = human[t - 1] if t > 0 else False
        human[t] = (r[t - delay] > up) if not previous else (r[t - delay] > down)
    return human''',
    },
}
