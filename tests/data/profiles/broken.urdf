<robot name='x'><link name='a'><joint></robot>
