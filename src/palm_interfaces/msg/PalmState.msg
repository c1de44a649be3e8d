# A state of the part: hull edge `edge` lies flush on palm `palm` (CONTRACT.md section 1).
uint8 LEFT=0
uint8 RIGHT=1

# What `kind` says (an extension of the contract's fields): KIND_STATE for every state in a plan
# or belief; /palm/observed_state also reports the part moving (not settled yet), wedged (at rest
# on two vertices, flush on no palm) or fallen off the palms, with edge, palm and normal 0.
uint8 KIND_STATE=0
uint8 KIND_MOVING=1
uint8 KIND_WEDGED=2
uint8 KIND_FELL=3

uint32 edge       # hull edge in the contract's numbering (edge i runs from hull vertex i to i+1)
uint8 palm        # LEFT or RIGHT
float64 normal    # the edge's outward normal in the part frame, radians in (-pi, pi]
uint8 kind        # KIND_STATE unless this is an observation of a part that is in no state
