condition: marks visited
robots: 6
