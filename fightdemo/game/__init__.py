"""The game: fighters' behaviour logic, the fixed-step loop, headless runs."""
