"""A one-dimensional task for fast DAgger and HG-DAgger tests: x_{t+1} = x_t + 0.5 a_t for 10 steps,
success when |x| < 0.1 at the end; the expert plays a = -x (clipped to the action bounds)."""

import gymnasium as gym
import numpy as np


class Line(gym.Env):
    observation_space = gym.spaces.Box(-10, 10, (1,), dtype=np.float64)
    action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float64)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = self.np_random.uniform(-1, 1, size=1), 0
        return self.x.copy(), {}

    def step(self, action):
        self.x = np.clip(self.x + 0.5 * np.clip(action, -1, 1), -10, 10)
        self.t += 1
        done = self.t >= 10
        return self.x.copy(), -float(abs(self.x[0])), False, done, {"is_success": abs(self.x[0]) < 0.1}


def line_expert(obs):
    return np.clip(-np.asarray(obs, dtype=np.float64), -1, 1)
