"""Local obstacle avoider (paper Section 4): Braitenberg's vehicle No.3c, optionally with the artificial amygdala."""
