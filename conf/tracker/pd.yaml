# Conventional tracker: Kanayama law eq. (17), velocity limiter, per-wheel discrete PD (the CFC).
defaults:
  - /navexp_schema_tracker@_here_
name: pd
