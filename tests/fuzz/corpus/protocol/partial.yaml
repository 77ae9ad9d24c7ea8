friction: 0.5
shake_cycles: 0
hold_s: 0
