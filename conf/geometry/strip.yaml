# Strip H x W (xi), edge crack from the left edge to crack_tip * W (kind: strip | treadmill | centered)
kind: strip
H: 20.37
W: 39.9
crack_tip: 0.3
end_margin: 6.0
# treadmill only: the tip is kept at tip_window * W
tip_window: 0.5
# centered only: length (xi) of the centred seed crack
seed_length: 10.0
# treadmill only: absorbing layers at both ends of the window, width in xi (null: W/10) and strength
sponge_width: null
sponge_strength: 10.0
