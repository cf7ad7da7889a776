# No local avoider: the Kanayama law always drives; unknown obstacles are still sensed, logged and collided with.
defaults:
  - /navexp_schema_avoider@_here_
name: none
