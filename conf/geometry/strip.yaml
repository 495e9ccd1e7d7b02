# Strip H x W (xi), seed crack from the left edge to crack_tip * W
H: 30.03
W: 60.06
crack_tip: 0.5
end_margin: 6.0
