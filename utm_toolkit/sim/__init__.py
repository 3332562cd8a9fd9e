"""utm_toolkit.sim"""
