# Strip H x W (xi), seed crack from the left edge to crack_tip * W
H: 20.16
W: 44.1
crack_tip: 0.3
end_margin: 6.0
