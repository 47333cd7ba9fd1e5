"""The paper's systems (the cart-pole, the three-link biped) and reaching a posture with any fixed-base arm."""
