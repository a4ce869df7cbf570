"""`fgrn-warp list`: what the package holds, the packaged robots, experiments and
champions, one line each (its `cli`)."""
