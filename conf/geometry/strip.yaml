# Strip H x W (xi), seed crack from the left edge to crack_tip * W
H: 20.37
W: 39.9
crack_tip: 0.3
end_margin: 6.0
