//! navigator: the STE-VLN navigator node (see README).
