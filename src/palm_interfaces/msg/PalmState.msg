# A state of the part: hull edge `edge` lies flush on palm `palm` (CONTRACT.md section 1).
uint8 LEFT=0
uint8 RIGHT=1

uint32 edge       # hull edge in the contract's numbering (edge i runs from hull vertex i to i+1)
uint8 palm        # LEFT or RIGHT
float64 normal    # the edge's outward normal in the part frame, radians in (-pi, pi]
