# The Kobuki's core sensor packet (50 Hz from the base), field for field as the driver sends it.

# bumper bits
uint8 BUMPER_RIGHT  = 1
uint8 BUMPER_CENTRE = 2
uint8 BUMPER_LEFT   = 4

# wheel drop bits
uint8 WHEEL_DROP_RIGHT = 1
uint8 WHEEL_DROP_LEFT  = 2

# cliff bits
uint8 CLIFF_RIGHT  = 1
uint8 CLIFF_CENTRE = 2
uint8 CLIFF_LEFT   = 4

# button bits
uint8 BUTTON0 = 1
uint8 BUTTON1 = 2
uint8 BUTTON2 = 4

# charger
uint8 DISCHARGING      = 0
uint8 DOCKING_CHARGED  = 2
uint8 DOCKING_CHARGING = 6
uint8 ADAPTER_CHARGED  = 18
uint8 ADAPTER_CHARGING = 22

# over current
uint8 OVER_CURRENT_LEFT_WHEEL  = 1
uint8 OVER_CURRENT_RIGHT_WHEEL = 2
uint8 OVER_CURRENT_BOTH_WHEELS = 3

# digital input bits
uint8 DIGITAL_INPUT0 = 1
uint8 DIGITAL_INPUT1 = 2
uint8 DIGITAL_INPUT2 = 4
uint8 DIGITAL_INPUT3 = 8
uint8 DB25_TEST_BOARD_CONNECTED = 64

std_msgs/Header header

uint16 time_stamp      # ms since the base was switched on (wraps)
uint8  bumper          # bumper bits
uint8  wheel_drop      # wheel drop bits
uint8  cliff           # cliff bits
uint16 left_encoder    # ticks (wraps)
uint16 right_encoder
int8   left_pwm        # -100..100 % of the maximum voltage
int8   right_pwm
uint8  buttons         # button bits
uint8  charger         # charger state
uint8  battery         # 0.1 V units (16.1 V -> 161)

uint16[] bottom        # cliff sensors' ADC readings: right, centre, left

uint8[] current        # motor currents, 10 mA units: left, right
uint8   over_current

uint16   digital_input
uint16[] analog_input
