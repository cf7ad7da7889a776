# @package _global_
# No experiment bundle: the default integrated run (conf/config.yaml). `experiment=<name>` selects a bundle
# of conf/experiment/; an unknown name fails at composition and lists the bundles.
