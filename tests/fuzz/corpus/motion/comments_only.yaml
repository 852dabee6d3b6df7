# kinteach-motion

   
