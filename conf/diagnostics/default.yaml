# J-integral contour around the tip (xi): half length ahead of / behind the tip and half height; null: H/5
J_half_length: null
J_half_height: null
