"""Looking at results:

- ``ilcourse.viz.plots``: matplotlib figures (and the top-down replay page);
- ``ilcourse.viz.replay``: 3D replays of rollouts, the expert shown as a ghost beside the learner,
  as one offline HTML page; ``ilcourse.viz.scene`` builds their scene from the task's own shapes
  (``env.replay_shapes``);
- ``ilcourse.viz.live``: the live meshcat viewer (a server on 127.0.0.1 only);
- ``ilcourse.viz.paths``: Steer paths from above (02b); ``ilcourse.viz.teleop``: driving Steer yourself.

Import the submodule you need; importing this package imports and starts nothing.
"""
