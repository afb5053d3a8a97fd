"""Surface tension: least area at fixed volume (statics), with walls at contact angles."""
