name: relational_attention_example
description: relational, 6x6 with 2 robots, 5 grassfire imitation episodes then PPO; for the attention figure only
robots: 2
arena: {rows: 6, cols: 6}
steps: 150
episodes: 15
sharing: shared
imitation: {expert: grassfire, episodes: 5}
ppo: {policy: relational}
