# Run 5 with the optional `finish` reward (issue 15): +50 to every robot in the step the last dirty
# tile is cleaned. Beside the reference run 5 (finish off), to see whether a terminal bonus helps
# find the last dirty tiles once epsilon has decayed.
name: run5_finish_reward
description: run 5 + finish reward 50
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 50000
episodes: 100
update: episode
checkpoint_every: 5
reward: {finish: 50.0}
seed: 5
