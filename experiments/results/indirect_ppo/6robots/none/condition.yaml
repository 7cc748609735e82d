condition: none
robots: 6
