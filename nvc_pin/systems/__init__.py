"""The paper's systems (the cart-pole, the three-link biped), reaching a posture with any fixed-base arm, and
floating-base quadrupeds standing and trotting (:mod:`.legged`)."""
