"""Studies on the robots: the paper's scenarios and tables, the simplified model's error."""
