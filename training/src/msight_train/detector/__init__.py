"""YOLOX-nano detector training, written in the project (torch; never imported at run time)."""
