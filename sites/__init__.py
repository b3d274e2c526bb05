"""Real buildings and recordings: trace readers, floor plans to runtime maps, AP-map calibration."""
