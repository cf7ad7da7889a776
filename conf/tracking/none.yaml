# @package _global_
# tracking=none (default): no experiment-tracker mirror.
tracking:
  backend: none
