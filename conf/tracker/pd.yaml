# Conventional tracker: Kanayama law eq. (17), velocity limiter, per-wheel discrete PD (the CFC).
defaults:
  - base_tracker
name: pd
