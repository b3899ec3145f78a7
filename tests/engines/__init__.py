"""Other renderers run as oracles by the tests: three.js r188 in headless Chromium (``threejs_oracle``)."""
