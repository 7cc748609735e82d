# portable_shared_2robots_tuned.yaml with MAPPO's centralised critic (ppo.critic: central): the
# critic reads each robot's observation and the arena's global state (every tile's truth, every
# robot's pose); the actor, and so the trained team, reads the observation only. Same seeds and
# hyper-parameters as the decentralised run, so the runs pair up.
name: mappo_portable_shared_2robots_tuned
description: portable_shared_2robots_tuned with a centralised critic (MAPPO) over the global
  state, 4096 episodes
robots: 2
arena:
  rows: 10
  cols: 10
  dirt: reference
  obstacles: reference
steps: 1000
episodes: 4096
update: every:128
sharing: shared
epsilon: null
observation: portable
compass: true
ego_map: true
blocked: true
backend: tiles
n_envs: 64
torch_threads: 1
checkpoint_every: 1024
seed: 200
ppo:
  batch_size: 4096
  n_epochs: 8
  learning_rate: 0.0008781679291162114
  ent_coef: 0.0017451842382799475
  gamma: 0.95
  critic: central
reward:
  step: -1.0
