"""utm_toolkit.geometry"""
