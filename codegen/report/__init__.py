"""What quadgen draws and writes for people: figures, the frame picture, the configuration reference."""
