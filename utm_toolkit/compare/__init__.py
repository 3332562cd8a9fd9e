"""utm_toolkit.compare"""
