# ego_compass_shared_2robots_tuned.yaml plus the blocked sensor (blocked: true, 1.0 when the
# robot's last step ended in a contact): two tuned learners met head-on and pushed against each
# other for hundreds of steps, their observations unchanged; the same seeds, so the runs pair up.
name: ego_compass_blocked_shared_2robots_tuned
description: the tuned 2-robot learner with the blocked sensor (its last step ended
  in a contact), 4096 episodes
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
reward:
  step: -1.0
