"""The simulated robot: holds the hidden true world and executes actions received over Zenoh."""
