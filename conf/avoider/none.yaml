# No local avoider: the Kanayama law always drives; unknown obstacles are still sensed, logged and collided with.
defaults:
  - base_avoider
name: none
