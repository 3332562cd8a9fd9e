"""utm_toolkit.planners"""
