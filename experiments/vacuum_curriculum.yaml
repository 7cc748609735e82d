# The robot vacuum of issue 11 (the seed's chapters 3-6) for one robot: battery, charging base,
# 36-beam LiDAR mapping into the private map, an 11 x 11 map patch, the seed's reward terms, the
# multi-encoder PPO policy and a curriculum over the five room levels. NOT TRAINED at this size: it
# needs far more CPU than the shared 2-core machine it was written on; vacuum_curriculum_small.yaml
# is the reduced-scale version that was trained (experiments/README.md).
name: vacuum_curriculum
description: 1 robot vacuum, levels 0-4 unlocked at 70 % held-out success, multi-encoder PPO
robots: 1
steps: 600
episodes: 3000
update: every:256
observation: local
reward: {return_bonus: 10.0, base_nudge: 1.0, base_nudge_low_battery: 2.0, linger: -0.25, depletion: -10.0}
battery: {}
lidar: {beams: 36, range: 2.0, noise: 0.01}
patch_radius: 5
curriculum: {levels: [0, 1, 2, 3, 4], maps_per_level: 8, held_out: 2, threshold: 0.7, eval_every: 50,
             min_clean: 0.8}
ppo: {policy: multi_encoder, batch_size: 256, n_epochs: 4}
seed: 11
