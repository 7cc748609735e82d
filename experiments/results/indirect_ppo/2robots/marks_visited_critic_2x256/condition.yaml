condition: marks visited, critic 2x256
robots: 2
