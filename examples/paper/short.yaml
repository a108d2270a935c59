# Short P1 settings for the README's demo (the defaults are warm_steps 2000, outer 15, polish 300).
warm_steps: 1000
outer: 6
polish: 40
