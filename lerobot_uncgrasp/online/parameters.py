"""The parameter buffer: the newest weights of every ensemble agent, and checkpoint snapshots.

Learners push their agent's weights every `sync_every` updates; actors pull the whole ensemble
when the version moved. At every checkpoint step each learner also deposits a snapshot (weights
and optimizer state); the driver takes a snapshot once all agents have delivered it and writes a
LeRobot checkpoint from it.
"""

from __future__ import annotations

import time


class ParameterBuffer:
    def __init__(self, num_agents: int):
        self.num_agents = num_agents
        self.version = 0
        self.states: dict[int, dict] = {}
        self.steps: dict[int, int] = {}
        self.infos: dict[int, dict] = {}
        self.snapshots: dict[int, dict[int, tuple[dict, dict]]] = {}
        self.last_push_time = dict.fromkeys(range(num_agents), 0.0)

    def push(self, agent: int, step: int, state: dict, info: dict | None = None) -> int:
        """Publish agent `agent`'s weights after `step` updates; returns the new version."""
        if step < self.steps.get(agent, -1):
            return self.version  # a restarted learner replaying an older step: keep the newer weights
        self.states[agent] = state
        self.steps[agent] = int(step)
        self.infos[agent] = dict(info or {})
        self.last_push_time[agent] = time.time()
        self.version += 1
        return self.version

    def pull(self, seen_version: int) -> tuple[int, dict[int, dict], dict[int, int]] | None:
        """(version, {agent: weights}, {agent: step}) if anything newer than `seen_version`, else None."""
        if self.version <= seen_version or not self.states:
            return None
        return self.version, dict(self.states), dict(self.steps)

    def latest(self, agent: int) -> tuple[int, dict] | None:
        """(step, weights) of one agent, for a restarted learner to continue from."""
        if agent not in self.states:
            return None
        return self.steps[agent], self.states[agent]

    def deposit_snapshot(self, agent: int, step: int, state: dict, optimizer_state: dict) -> None:
        self.snapshots.setdefault(int(step), {})[agent] = (state, optimizer_state)

    def take_snapshot(self) -> tuple[int, dict[int, tuple[dict, dict]]] | None:
        """The oldest snapshot all agents delivered, removed from the buffer; None if none is complete."""
        for step in sorted(self.snapshots):
            if len(self.snapshots[step]) == self.num_agents:
                return step, self.snapshots.pop(step)
        return None

    def status(self) -> dict:
        return {"version": self.version, "steps": dict(self.steps), "infos": dict(self.infos)}


def make_parameter_buffer_actor(num_agents: int, node_id: str | None = None):
    """A restartable Ray actor, on node `node_id` when given (the driver's: a restart there would
    lose the weights and snapshots it holds, so it should not die with another node)."""
    import ray

    from lerobot_uncgrasp.online.replay import on_node

    options = {"scheduling_strategy": on_node(node_id)} if node_id else {}
    return ray.remote(max_restarts=-1, max_task_retries=-1, num_cpus=0)(ParameterBuffer).options(**options).remote(num_agents)
