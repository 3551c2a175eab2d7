"""Plausible wrong answers to notebook 04c's exercise (format: grading/README.md Part 1).

Each description starts with the class of mistake it stands for."""

_SIG = '''def delayed_gate(risks, threshold, release, delay):
    risks = np.asarray(risks, dtype=float)
    human = np.zeros(len(risks), dtype=bool)
    in_control = False
'''

WRONG_ANSWERS = {
    "delayed_gate": {
        "[package-call] runs the package's SimulatedHuman on the risks":
            '''def delayed_gate(risks, threshold, release, delay):
    from ilcourse.algos.hg_dagger import SimulatedHuman
    # an expert that always says 0 and a learner action equal to the risk: the gate's risk is |r_t|
    human = SimulatedHuman(lambda obs: np.zeros(1), threshold=threshold, release=release,
                           release_steps=1, delay=delay)
    return np.array([human.gate(None, np.array([r])) for r in risks], dtype=bool)''',
        "[boundary] takes over at a risk equal to the threshold (>= instead of >)": _SIG + '''\
    for t in range(len(risks)):
        if t >= delay:
            perceived = risks[t - delay]
            if not in_control and perceived >= threshold:
                in_control = True
            elif in_control and perceived <= release:
                in_control = False
        human[t] = in_control
    return human''',
        "[formula] a spike filter (risk above threshold for delay consecutive steps) instead of a delay":
            _SIG + '''\
    above = 0
    for t in range(len(risks)):
        above = above + 1 if risks[t] > threshold else 0
        if not in_control and above >= max(delay, 1):
            in_control = True
        elif in_control and risks[t] <= release:
            in_control = False
        human[t] = in_control
    return human''',
        "[sign] looks ahead instead of back (risk of step t + delay)": _SIG + '''\
    for t in range(len(risks)):
        if t + delay < len(risks):
            perceived = risks[t + delay]
            if not in_control and perceived > threshold:
                in_control = True
            elif in_control and perceived <= release:
                in_control = False
        human[t] = in_control
    return human''',
        "[off-by-one] reacts delay - 1 steps late": _SIG + '''\
    for t in range(len(risks)):
        if t >= delay - 1:
            perceived = risks[max(t - delay + 1, 0)]
            if not in_control and perceived > threshold:
                in_control = True
            elif in_control and perceived <= release:
                in_control = False
        human[t] = in_control
    return human''',
        "[missing-term] no hysteresis (hands back as soon as the risk is below the threshold)": _SIG + '''\
    for t in range(len(risks)):
        if t >= delay:
            in_control = risks[t - delay] > threshold
        human[t] = in_control
    return human''',
        "[convention] before the delay has passed, it already reacts to the first risk": _SIG + '''\
    for t in range(len(risks)):
        perceived = risks[max(t - delay, 0)]
        if not in_control and perceived > threshold:
            in_control = True
        elif in_control and perceived <= release:
            in_control = False
        human[t] = in_control
    return human''',
        "[shape] returns only the steps after the delay (the first delay steps are left out)": _SIG + '''\
    out = []
    for t in range(delay, len(risks)):
        perceived = risks[t - delay]
        if not in_control and perceived > threshold:
            in_control = True
        elif in_control and perceived <= release:
            in_control = False
        out.append(in_control)
    return np.array(out, dtype=bool)''',
        "[dtype] returns 0/1 integers: as a mask they index steps 0 and 1 instead of selecting": _SIG + '''\
    for t in range(len(risks)):
        if t >= delay:
            perceived = risks[t - delay]
            if not in_control and perceived > threshold:
                in_control = True
            elif in_control and perceived <= release:
                in_control = False
        human[t] = in_control
    return human.astype(int)''',
    },
}
