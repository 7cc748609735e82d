condition: none
robots: 2
