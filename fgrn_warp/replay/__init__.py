"""See what evolved: replay one evaluation and draw it (animation, gait diagram, the
FGRN inside each module, USD through Newton's viewer). `python -m fgrn_warp replay`."""
