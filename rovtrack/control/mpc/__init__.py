"""control/mpc"""
