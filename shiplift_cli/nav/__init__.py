"""Mobile-robot navigation: costmaps, planners and controllers."""
