condition: rt-ALOHA p=0.3
robots: 6
