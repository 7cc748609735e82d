condition: marks visited
robots: 2
