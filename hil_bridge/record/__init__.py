"""What a run leaves behind: ROS bags (:mod:`.bag`), captures and plots."""
